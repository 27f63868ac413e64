"""The project file: one YAML file for a powertrain, checked by one schema (pydantic),
from which ``kdf project schema`` writes the JSON Schema an editor checks a file with."""
from typing import Annotated, Literal

from pydantic import Field, model_validator

from kdf_sim.common.validation import InputError
from kdf_sim.project.design_schema import DesignSection
from kdf_sim.project.drivetrain_schema import (
    Crankshaft,
    Device,
    Drive,
    Dyno,
    Kdf,
    Load,
    Lumped,
    Rig,
    Rigid,
)
from kdf_sim.project.engine_schema import Engine
from kdf_sim.project.quantities import Section

FORMAT = 'kdf project 1'


class Project(Section):
    """A powertrain: the engine, its crankshaft, the flywheel devices, the KDF mechanism,
    the driveline and its load, the test rig, and the controller's lookup table."""
    format: Literal['kdf project 1'] = Field(description='the version of this schema')
    name: Annotated[str, Field(min_length=1, max_length=100, pattern=r'^[A-Za-z0-9_.-]+$')]
    description: str = ''
    engine: Engine
    crankshaft: Crankshaft = Rigid(model='rigid')
    device: Device = Device()
    kdf: Kdf | None = None
    driveline: Drive = Drive()
    load: Load = Dyno(type='dyno')
    rig: Rig = Rig()
    table: str | None = Field(None, description="the controller's lookup table (a kdf table "
                                                'file), relative to the project')
    design: DesignSection = Field(DesignSection(), description='what kdf design sizes the KDF '
                                                               'for, within which bounds')

    @model_validator(mode='after')
    def _check(self):
        cylinders = len(self.engine.firing_order)
        if isinstance(self.crankshaft, Lumped):
            if len(self.crankshaft.throws) != cylinders:
                raise InputError('crankshaft.throws', f'needs one node per cylinder '
                                                      f'({cylinders}), got '
                                                      f'{len(self.crankshaft.throws)}')
            if self.engine.torque is not None:
                raise InputError('engine.torque', 'a gas torque map acts on the crankshaft as a '
                                                  'whole: it needs crankshaft.model rigid (or '
                                                  'give engine.pressure)')
        if self.device.fitted == 'kdf' and self.kdf is None:
            raise InputError('kdf', 'is required with device.fitted kdf (or run kdf design '
                                    'to size one)')
        if self.device.fitted == 'none' and not isinstance(self.crankshaft, Lumped):
            raise InputError('device.fitted', 'none (the crankshaft alone) needs a lumped '
                                              'crankshaft whose last node is the flywheel')
        return self
