"""Regenerate config.h and modelDescription.xml of every plant model after a change
of plant/generate.py: the generator's output for the paper's topology (the FC F and
the battery B of Table II) with each model's default parameters, into its folder
fmu/<model> (plant/models.py: DroopMicrogrid, the phasor plant, and
DroopMicrogridEMT, the detailed plant). A test checks that the committed files
are this output, byte for byte.

    python scripts/regenerate_fmu_sources.py
"""

from microgrid import paper
from plant.generate import write_sources
from plant.models import MODELS
from plant.resources import FMU_SOURCE_DIR

if __name__ == "__main__":
    for model in MODELS:
        folder = FMU_SOURCE_DIR / model.folder
        write_sources(folder, paper(), model.dynamics())
        print(f"written: {folder / 'config.h'}, {folder / 'modelDescription.xml'}")
