"""The studies' tests use the scenario fixtures of the package's tests."""
from tests.conftest import blow_test, rise  # noqa: F401
