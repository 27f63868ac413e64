"""The benchmarks of ``kdf bench``."""
