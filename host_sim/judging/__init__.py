"""How a flown run is judged: its metrics, the mission outcome and the figures."""
