"""Place categorization from panoramic LiDAR scans (Nakashima et al., Advanced Robotics 2018)."""

__version__ = "0.1.0"

CATEGORIES = ("coast", "forest", "parking_in", "parking_out", "residential", "urban")
MODALITIES = ("depth", "reflectance", "both")
