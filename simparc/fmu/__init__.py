"""FMU plants: a Functional Mock-up Unit (FMI 2.0 or 3.0) as simparc's continuous plant.

``plant: {fmu: servo.fmu, ...}`` in an architecture file makes the plant an ``FMUPlant``, a
``simparc.plant_contracts.PlantModel`` built from the FMU:

- *model exchange*: the FMU gives its continuous states and their derivatives and simparc's own
  integrators (``plant.integrator``) integrate them, like any Python plant model;
- *co-simulation*: the FMU is stepped with its own solver from one I/O instant of the kernel to
  the next (``fmi2DoStep`` / ``fmi3DoStep``), through the optional ``step`` member of a plant
  model that ``kernel.plantrt.PlantRT`` calls instead of its integrator.

Actuators drive the FMU's inputs, sensors read its outputs and states by variable name, the
recorded rows hold its states, outputs and inputs. ``description`` reads and checks the model
description (located errors at validation), ``values`` turns YAML values into FMU values
(types, array shapes, units), ``instance`` wraps one FMPy instance, ``plant`` is the plant model.

FMPy (``pip install simparc[fmu]``) is imported only when an FMU is opened: importing this
package costs nothing.
"""

from __future__ import annotations

from .errors import FMUError
from .plant import FMU_MODEL, CoSimulationPlant, FMUPlant, ModelExchangePlant, open_fmu_plant

__all__ = ["FMU_MODEL", "CoSimulationPlant", "FMUError", "FMUPlant", "ModelExchangePlant", "open_fmu_plant"]
