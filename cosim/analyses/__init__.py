"""What is made of finished runs: metrics, the synchronized-motion validation, the
small-signal model, a campaign's per-window statistics, and the figures."""
