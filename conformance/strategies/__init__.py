"""The one library of Hypothesis strategies (and byte-level mutators) the checks, the fuzzer and
the tests draw from; each reads its ranges from the declarations (``codec``, ``idl``, ``hand``,
``data``) and imports nothing above them.

- :mod:`~conformance.strategies.values`: single values (float32 bit patterns, mode fields and
  bytes, raw fields, physical values valid/boundary/non-finite, the shim's JSON float);
- :mod:`~conformance.strategies.frames`: RS485 motor frames, valid and invalid;
- :mod:`~conformance.strategies.messages`: DDS messages (any IDL struct; HandCmd_/HandState_
  JSON with any bits; commands a bridge must actuate or refuse);
- :mod:`~conformance.strategies.mutators`: byte-level mutations of frames and streams, in two
  CRC classes (Hypothesis strategies and the campaign's seeded expansion);
- :mod:`~conformance.strategies.requests`: shim request arguments per op (the codec-role
  property checks) and the fuzzer's requests per op and target.
"""
