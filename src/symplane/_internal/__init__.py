"""The private kernels every package of symplane shares; nothing here is public API.

- :mod:`.backend`: the numpy/torch namespace, the dtype policy, float64 host helpers;
- :mod:`.checks`: the one home of every generic argument check and conversion;
- :mod:`.moments`: weighted, centred first and second moments (every fit reduces to them);
- :mod:`.angles`: the sign-invariant angle between planes;
- :mod:`.io`: atomic writes and checked reads of files;
- :mod:`.optional`: lazy imports of optional dependencies with actionable messages;
- :mod:`.types`: array type aliases.

The modules here import nothing of symplane but :mod:`symplane.errors`, :mod:`symplane.options`
and each other (the house rules: ``docs/contributing.rst``).
"""
