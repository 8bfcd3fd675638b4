"""Robot descriptions and parameter sets (YAML) and the MultibodyPlant built from them."""
