import os

from hypothesis import HealthCheck, settings

# `rigkit demo` and `rigkit preview` start `rigkit compile` in the background after a run when
# the install has no ahead-of-time module; the tests' commands must not (tests/test_aot.py
# builds one where it needs it).
os.environ.setdefault("RIGKIT_AOT_BUILD", "0")

# Reference implementations JIT-compile on first use (clifford uses numba), so wall-clock
# deadlines would measure the compiler, not rigkit.
settings.register_profile("rigkit", deadline=None, suppress_health_check=[HealthCheck.too_slow], max_examples=100)
settings.register_profile(
    "ci", deadline=None, suppress_health_check=[HealthCheck.too_slow], max_examples=100, derandomize=True
)
settings.load_profile("ci" if os.environ.get("CI") else "rigkit")
