"""Dataset tools: Atari Grand Challenge (AGC) layout reading/writing, conversion and recording."""
