"""Studies built on campaigns: the localisation over random scenarios, the orbit bias, the benchmark."""
