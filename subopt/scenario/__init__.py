"""Scenario files: YAML loaded into typed, validated settings (see docs/scenario.md)."""
from .consistency import with_options
from .load import load_scenario
from .settings import CaptiveMotion, Scenario, Schedule, SimulationSettings, ValveSchedule

__all__ = ["load_scenario", "Scenario", "Schedule", "ValveSchedule", "CaptiveMotion",
           "SimulationSettings", "with_options"]
