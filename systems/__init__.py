"""Drake LeafSystems of the cornerlab digital twin, one concern per module."""
