"""Muscle geometry: path points, lengths, lengthening speeds, moment arms."""
