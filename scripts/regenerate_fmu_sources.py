"""Regenerate config.h and modelDescription.xml of both plant models after a change
of plant/generate.py: the generator's output for the paper's topology (the FC F and
the battery B of Table II) with each model's default parameters, into
fmu/DroopMicrogrid (the phasor plant) and fmu/DroopMicrogridEMT (the detailed
plant). A test checks that the committed files are this output, byte for byte.

    python scripts/regenerate_fmu_sources.py
"""

from microgrid import paper
from plant.generate import model_name, write_sources
from plant.parameters import DetailedDynamics, PlantDynamics
from plant.resources import FMU_SOURCE_DIR

if __name__ == "__main__":
    for dynamics in (PlantDynamics(), DetailedDynamics()):
        folder = FMU_SOURCE_DIR / model_name(dynamics)
        write_sources(folder, paper(), dynamics)
        print(f"written: {folder / 'config.h'}, {folder / 'modelDescription.xml'}")
