"""The Python declarations match the IDL files field by field; constructors build sane messages."""

import re
from pathlib import Path

import pytest

from conformance.codec.f32 import f32_bits
from conformance.idl import legacy, types, variants
from conformance.idl.layout import Array, Prim, Seq, Struct, layout_of
from conformance.idl.reference_ids import load_reference_ids
from conformance.idl.typeids import python_type_ids, wire_type_name

IDL_DIR = Path(types.__file__).parent

# IDL spelling -> cyclonedds-python primitive name
_IDL_PRIMS = {"octet": "byte", "uint8": "uint8", "float": "float32", "unsigned long": "uint32",
              "short": "int16", "char": "char"}
_MEMBER = re.compile(r"^\s*(sequence<([\w:]+)>|unsigned long|[\w:]+)\s+(\w+)(?:\[(\d+)\])?\s*;", re.M)


def parse_idl(path: Path) -> dict[str, list[tuple[str, str]]]:
    """{struct name: [(field name, shape)]} from the simple IDL we write (one member per line)."""
    text = re.sub(r"//[^\n]*", "", path.read_text())
    out = {}
    for m in re.finditer(r"@final\s+struct\s+(\w+)\s*\{(.*?)\};", text, re.S):
        fields = []
        for t, seq_elem, name, n in _MEMBER.findall(m.group(2)):
            if seq_elem:
                shape = f"seq<{seq_elem.split('::')[-1]}>"
            else:
                shape = _IDL_PRIMS.get(t, t.split("::")[-1])
            if n:
                shape = f"{shape}[{n}]"
            fields.append((name, shape))
        out[m.group(1)] = fields
    return out


def shape_of(node) -> str:
    if isinstance(node, Prim):
        return node.name
    if isinstance(node, Array):
        return f"{shape_of(node.elem)}[{node.length}]"
    if isinstance(node, Seq):
        return f"seq<{shape_of(node.elem)}>"
    assert isinstance(node, Struct)
    return node.cls.__idl_typename__.split(".")[-1]


def python_fields(cls) -> list[tuple[str, str]]:
    return [(name, shape_of(node)) for name, node in layout_of(cls).fields]


def test_current_idl_parses_to_the_six_structs():
    idl = parse_idl(IDL_DIR / "unitree_hg.idl")
    assert list(idl) == ["MotorCmd_", "MotorState_", "PressSensorState_", "IMUState_", "HandCmd_", "HandState_"]
    assert idl["MotorCmd_"][0] == ("mode", "byte")
    assert idl["HandState_"][1] == ("press_sensor_state", "seq<PressSensorState_>")


@pytest.mark.parametrize("cls", types.ALL_TYPES, ids=lambda c: c.__name__)
def test_current_classes_match_idl_field_by_field(cls):
    idl = parse_idl(IDL_DIR / "unitree_hg.idl")
    assert python_fields(cls) == idl[cls.__name__]


@pytest.mark.parametrize("cls", types.ALL_TYPES + legacy.LEGACY_TYPES, ids=lambda c: c.__name__)
def test_classes_are_final_keyless_and_named_like_unitree(cls):
    assert cls.__idl_annotations__.get("extensibility") == "final"
    assert cls.__idl_typename__.startswith("unitree_hg.msg.dds_.")
    assert types.wire_type_name(cls).startswith("unitree_hg::msg::dds_::")
    cls.__idl__.populate()
    assert cls.__idl__.keyless


def test_legacy_classes_match_legacy_idl():
    idl = parse_idl(IDL_DIR / "unitree_hg_legacy.idl")
    by_name = {types.wire_type_name(c).split("::")[-1]: c for c in
               (types.MotorCmd_, types.MotorState_, types.IMUState_) + legacy.LEGACY_TYPES}
    assert set(by_name) == set(idl)
    for name, cls in by_name.items():
        assert python_fields(cls) == idl[name], name


def test_legacy_differs_from_current_exactly_where_documented():
    cur = parse_idl(IDL_DIR / "unitree_hg.idl")
    old = parse_idl(IDL_DIR / "unitree_hg_legacy.idl")
    changed = {n for n in cur if cur[n] != old[n]}
    assert changed == {"HandCmd_", "HandState_", "PressSensorState_"}
    assert [f for f, _ in old["HandState_"]] == ["motor_state", "imu_state", "press_sensor_state",
                                                 "power_v", "power_a", "reserve"]
    assert [f for f, _ in old["HandCmd_"]] == ["motor_cmd"]


def test_same_typename_classes_coexist_in_one_process():
    # Same wire names, different layouts, different identifiers, both usable side by side.
    for cur, old in ((types.HandCmd_, legacy.LegacyHandCmd_), (types.HandState_, legacy.LegacyHandState_),
                     (types.PressSensorState_, legacy.LegacyPressSensorState_)):
        a, b = python_type_ids(cur), python_type_ids(old)
        assert a.type_name == b.type_name
        assert a.minimal != b.minimal and a.complete != b.complete
    # Computing the legacy identifiers did not disturb the current ones (cache keyed by class):
    # they still equal the identifiers idlc 0.10.2 computed for the current layout, recorded in
    # conformance/idl/reference_ids.json (an independent value, not a second call).
    recorded = load_reference_ids("current")
    for cls in (types.HandCmd_, types.HandState_, types.PressSensorState_):
        assert python_type_ids(cls) == recorded[wire_type_name(cls)], cls.__name__
    assert len(types.make_hand_cmd().serialize()) == 220
    assert len(legacy.make_legacy_hand_cmd().serialize()) == 204


def test_python_uint8_variant_is_a_different_type_kind():
    # The trap: types.uint8 is TK_UINT8, IDL octet is TK_BYTE; same bytes, different type.
    assert python_type_ids(variants.Uint8MotorCmd_).minimal != python_type_ids(types.MotorCmd_).minimal
    msg = variants.Uint8MotorCmd_(mode=0x13, q=1.0, dq=0.0, tau=0.0, kp=0.0, kd=0.0, reserve=0)
    same = types.MotorCmd_(mode=0x13, q=1.0, dq=0.0, tau=0.0, kp=0.0, kd=0.0, reserve=0)
    assert msg.serialize() == same.serialize()


def test_ris_mode_bits():
    assert types.ris_mode(0) == 0x10
    assert types.ris_mode(6, timeout=True) == 0x96
    assert types.ris_mode(15, status=types.STATUS_LOCK) == 0x0F
    assert types.ris_mode(3, status=7, timeout=True) == 0xF3
    for bad in ((16,), (-1,), (0, 8)):
        with pytest.raises(ValueError):
            types.ris_mode(*bad)


def test_make_hand_cmd_is_well_formed():
    q = [0.1 * i for i in range(7)]
    m = types.make_hand_cmd(q=q, kp=1.5, kd=0.1)
    assert len(m.motor_cmd) == 7 and m.reserve == [0, 0, 0, 0]
    for i, c in enumerate(m.motor_cmd):
        assert c.mode == 0x10 + i
        assert c.reserve == 0
        assert c.kp == 1.5 and c.tau == 0.0 and c.dq == 0.0
        # values are float32 already, so encoding cannot change them
        assert c.q == pytest.approx(q[i], abs=1e-7) and f32_bits(c.q) == f32_bits(float(c.q))
    assert m.motor_cmd[1].kd != 0.1 and m.motor_cmd[1].kd == pytest.approx(0.1)  # rounded to float32
    stop = types.make_hand_cmd(timeout=True)
    assert [c.mode for c in stop.motor_cmd] == [0x90 + i for i in range(7)]


def test_make_hand_cmd_rejects_wrong_counts_and_ranges():
    with pytest.raises(ValueError, match="q: expected 7"):
        types.make_hand_cmd(q=[0.0] * 6)
    with pytest.raises(ValueError, match="kp: 1e"):
        types.make_hand_cmd(kp=1e39)


@pytest.mark.parametrize("sensors", [0, 7, 9])
def test_make_hand_state_sizes(sensors):
    s = types.make_hand_state(q=0.25, press_sensors=sensors, power_v=24.0)
    assert len(s.motor_state) == 7 and len(s.press_sensor_state) == sensors
    assert [m.mode for m in s.motor_state] == [0x10 + i for i in range(7)]
    assert all(len(p.pressure) == 12 and len(p.temperature) == 12 for p in s.press_sensor_state)
    assert s.power_v == 24.0 and s.motor_state[3].q == 0.25
    assert s.imu_state.quaternion == [1.0, 0.0, 0.0, 0.0]


def test_default_press_sensor_count_is_the_python_sdk_one():
    assert len(types.make_hand_state().press_sensor_state) == 7
