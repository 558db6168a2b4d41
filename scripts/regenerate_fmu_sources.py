"""Regenerate fmu/DroopMicrogrid/config.h and modelDescription.xml after a change
of plant/generate.py: the generator's output for the paper's topology (the FC F
and the battery B of Table II with the plant's default dynamics). A test checks
that the committed files are this output, byte for byte.

    python scripts/regenerate_fmu_sources.py
"""

from microgrid import paper
from plant.generate import write_sources
from plant.resources import FMU_SOURCE_DIR

if __name__ == "__main__":
    folder = FMU_SOURCE_DIR / "DroopMicrogrid"
    write_sources(folder, paper())
    print(f"written: {folder / 'config.h'}, {folder / 'modelDescription.xml'}")
