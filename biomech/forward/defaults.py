"""Defaults of forward simulation shared by the library and the command line (no imports, so that
the command line's help costs nothing)."""

#: Output samples per second when no output times are given (1 kHz: a toe moving at 30 rad/s
#: turns 1.7 deg between samples; at 100 Hz it would turn 17 deg and the motion would be lost).
DEFAULT_SAMPLE_RATE = 1000.0
