"""The GA coordinator: advances every running experiment, generation by generation, with the
database as the single source of truth."""

from server.coordinator.coordinator import Coordinator, CoordinatorConfig

__all__ = ["Coordinator", "CoordinatorConfig"]
