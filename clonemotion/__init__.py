"""CloneMotion: an arcade dance game that retargets and judges free motion (Baek et al. 2003)."""

__version__ = "0.1.0"
