"""The map file of ``kdf import`` (YAML, one schema): which topic and field each channel
becomes, which channel is the shaft angle and in what unit, the message types of topics that
several channels share, and how to read a file that does not say it itself (its time column,
start time, CSV delimiter and decimal mark). Errors name the map's field."""
import datetime
import re
from typing import Annotated, Literal

from pydantic import Field, Strict, ValidationError, model_validator

from kdf_sim.common.validation import InputError, shown
from kdf_sim.project.quantities import Section, count, input_error

# An absolute ROS 2 topic name: /token(/token)*, tokens of letters, digits and _ not starting
# with a digit.
TOPIC = re.compile(r'^(/[A-Za-z_][A-Za-z0-9_]*)+$')
# A field path into a message: names joined by '.', each maybe indexed [3] or [joint name].
FIELD = re.compile(r'^[A-Za-z][A-Za-z0-9_]*(\[[^\[\]]+\])?(\.[A-Za-z][A-Za-z0-9_]*'
                   r'(\[[^\[\]]+\])?)*$')
MSGTYPE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9]*$')
ANGLE_UNITS = ('rad', 'deg', 'pulses')


def split_target(text: str, where: str) -> tuple[str, str]:
    """(topic, field) of ``TOPIC[:FIELD]`` (field '' if not given); InputError naming
    ``where`` for a topic that is not an absolute ROS 2 name or a field that is no path."""
    topic, _, field = text.partition(':')
    if not TOPIC.match(topic):
        raise InputError(where, f'{shown(text)}: {shown(topic)} is not an absolute topic name '
                                '(/name/name: letters, digits and _, not starting with a digit)')
    if field and not FIELD.match(field):
        raise InputError(where, f'{shown(text)}: {shown(field)} is not a field path (names '
                                'joined by ., an index as data[3] or a joint as '
                                'position[crankshaft])')
    return topic, field


class ChannelMap(Section):
    """What one channel becomes."""
    to: str | None = Field(None, description='TOPIC or TOPIC:FIELD (default /NAME, '
                                             'std_msgs/msg/Float64 field data)')
    unit: str | None = Field(None, description="the channel's unit, where the file gives "
                                               'none or a wrong one')

    @model_validator(mode='after')
    def _check(self):
        if self.to is not None:
            split_target(self.to, 'to')
        return self


class AngleMap(Section):
    """The channel that is the shaft angle, written in rad."""
    channel: str = Field(description='the channel (as kdf import --list names it)')
    unit: Literal['rad', 'deg', 'pulses'] | None = Field(
        None, description="rad, deg or pulses (an encoder's count; default: the channel's own "
                          'unit, rad or deg)')
    pulses_per_rev: count(1, 10 ** 9, 'pulses per revolution of a count in pulses', None)

    @model_validator(mode='after')
    def _check(self):
        if (self.unit == 'pulses') != (self.pulses_per_rev is not None):
            raise InputError('pulses_per_rev', 'is required with unit pulses, and only then')
        return self


class ImportMap(Section):
    """A map file of kdf import."""
    channels: dict[str, ChannelMap] = Field(
        {}, description='by channel (NAME, or GROUP/NAME where names repeat across groups)')
    angle: AngleMap | None = Field(None, description='the channel that is the shaft angle')
    topics: dict[str, str] = Field({}, description='TOPIC: message type, for topics whose '
                                                   'fields several channels fill')
    constants: dict[str, float] = Field({}, description='TOPIC:FIELD: a value written in '
                                                        'every message of that topic')
    others: Literal['import', 'skip'] = Field('import', description='the channels the map '
                                                                    'does not name')
    time: str | None = Field(None, description='the time channel (TDMS) or column (CSV), '
                                               'where its name or unit does not tell')
    start_time: Annotated[datetime.datetime, Strict(False)] | None = Field(
        None, description="the file's start time (ISO 8601, UTC unless a zone is given), "
                          'for a file without one (CSV) or to replace its own')
    delimiter: Literal[',', ';', '\t'] | None = Field(None, description="the CSV's delimiter "
                                                                        '(default: detected)')
    decimal: Literal['.', ','] = Field('.', description="the CSV's decimal mark")

    @model_validator(mode='after')
    def _check(self):
        for topic, msgtype in self.topics.items():
            split_target(topic, f'topics.{topic}')
            if ':' in topic:
                raise InputError(f'topics.{topic}', 'is a topic: no :FIELD')
            if not MSGTYPE.match(msgtype):
                raise InputError(f'topics.{topic}', f'{shown(msgtype)} is not a message type '
                                                    '(package/msg/Name)')
        for target in self.constants:
            if not split_target(target, f'constants.{target}')[1]:
                raise InputError(f'constants.{target}', 'needs TOPIC:FIELD')
        return self

    def start_ns(self) -> int | None:
        """``start_time`` as ns since the Unix epoch (a time without a zone is UTC)."""
        if self.start_time is None:
            return None
        moment = self.start_time
        if moment.tzinfo is None:
            moment = moment.replace(tzinfo=datetime.timezone.utc)
        delta = moment - datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
        return (delta.days * 86400 + delta.seconds) * 10 ** 9 + delta.microseconds * 1000


def load_map(path: str | None) -> ImportMap:
    """The map file ``path`` read and checked (an empty map without one); InputError naming
    the field (``--map`` for the file itself)."""
    if not path:
        return ImportMap()
    from kdf_sim.common.config import load_config
    data = load_config(path, '--map', 'a kdf import map (channels:, angle:, ...)')
    try:
        return ImportMap.model_validate(data)
    except ValidationError as error:
        raise input_error(error, 'map') from None
