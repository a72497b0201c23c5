"""The simulated Dex3-1 hand: the project's reference IUT for the hand role.

``model`` (pure: state + command + time -> state, and the HandState_ it reports), ``wire`` (a fast
encoder proved equal to the reference codec), ``loop`` (the thin DDS loop), ``node`` (hands on a
domain), ``adapter`` (the ``sim`` IUT scheme) and ``cli`` (the ``dex3-conformance sim`` verb).
Behaviour and parameters: docs/dds.md.
"""
