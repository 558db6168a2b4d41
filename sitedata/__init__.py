"""The site's data and its forecasts: what the controller plans with and the plant
is fed.

- :mod:`sitedata.data`: the PV and load series of a run, from the shipped
  extracts (``data/``) or a user's files;
- :mod:`sitedata.sources`: reading a user's CSV files (columns, time zones, gaps,
  units);
- :mod:`sitedata.pvmodel`: weather to PV power with pvlib;
- :mod:`sitedata.forecast`: the ARIMA scenarios and the forecast intervals of
  eq. (21).

Below the controllers and the plant in the layers: it knows neither.
"""
