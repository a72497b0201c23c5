"""A fast XCDR1 encoder for the simulator's HandState_ (one precompiled ``struct`` per shape).

Why: the reference codec (``conformance.idl.cdr``) walks the type declaration for every field and
takes ~350 us for a 9-sensor HandState_; two hands at 1 kHz would spend most of a core on it. The
simulator's states have a fixed shape (7 motors, N sensors) and only finite floats, so one
``struct.Struct`` packs them in a few microseconds.

Callers may rely on: ``StatePacker(motors, sensors).pack(msg)`` returns exactly the bytes of
``conformance.idl.cdr.encode_hand_state(msg)`` for every HandState_ of that shape whose floats are
not NaN (``tests/test_sim_model.py`` proves it against the reference); a message of another shape
raises ValueError. For NaN payloads use the reference codec: ``struct`` quiets signalling NaNs.
"""

from __future__ import annotations

import struct
from itertools import chain

from conformance.hand.model import HAND
from conformance.idl.types import HandState_

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE, options 0
_MOTOR = "B3x4f2hf2II4I"  # mode, 3 padding bytes, q dq ddq tau_est, temperature[2], vol, sensor[2], motorstate, reserve[4]
_SENSOR = "12f12fII"  # pressure[12], temperature[12], lost, reserve
_TAIL = "4f3f3f3fh2x4f2I2I"  # imu (54 bytes), 2 padding bytes, power_v..device_v, error[2], reserve[2]


class StatePacker:
    """Packs HandState_ messages with ``motors`` motor states and ``sensors`` pressure sensors."""

    def __init__(self, motors: int = HAND.motors, sensors: int = HAND.pressure_sensors) -> None:
        self.motors, self.sensors = motors, sensors
        self._struct = struct.Struct("<I" + _MOTOR * motors + "I" + _SENSOR * sensors + _TAIL)

    @property
    def size(self) -> int:
        return len(_HEADER) + self._struct.size

    def pack(self, msg: HandState_) -> bytes:
        if len(msg.motor_state) != self.motors or len(msg.press_sensor_state) != self.sensors:
            raise ValueError(f"StatePacker is for {self.motors} motors and {self.sensors} sensors, not "
                             f"{len(msg.motor_state)} and {len(msg.press_sensor_state)}")
        imu = msg.imu_state
        values = chain(
            (self.motors,),
            chain.from_iterable((m.mode, m.q, m.dq, m.ddq, m.tau_est, *m.temperature, m.vol, *m.sensor, m.motorstate,
                                 *m.reserve) for m in msg.motor_state),
            (self.sensors,),
            chain.from_iterable((*p.pressure, *p.temperature, p.lost, p.reserve) for p in msg.press_sensor_state),
            (*imu.quaternion, *imu.gyroscope, *imu.accelerometer, *imu.rpy, imu.temperature,
             msg.power_v, msg.power_a, msg.system_v, msg.device_v, *msg.error, *msg.reserve),
        )
        return _HEADER + self._struct.pack(*values)

    def pack_values(self, values: tuple) -> bytes:
        """The bytes for fields already flattened in wire order (``sim.model.state_values``)."""
        return _HEADER + self._struct.pack(*values)
