"""The Dex3-1 DDS types: IDL, cyclonedds-python classes, strict XCDR1 codec, JSON mapping, XTypes
identifiers and the helpers to check them against Cyclone DDS 0.10.2.

Modules: ``types`` (current layout, constructors), ``legacy`` (pre-2025 layout, same names),
``variants`` (deliberately wrong declarations), ``cdr`` (encode/decode, ``CdrError``),
``jsonmap`` (shim JSON mapping, ``JsonMappingError``), ``f32`` (bit-exact float32), ``compare``
(bitwise equality), ``typeids`` / ``reference_ids`` / ``idlc`` / ``gen_reference_ids`` (type
identifiers), ``cyclone_config`` (loopback Cyclone XML), ``discovery`` (announced types of remote
endpoints), ``strategies`` (Hypothesis).

Only ``idlc`` and ``discovery`` do I/O (a subprocess, DDS).
"""
