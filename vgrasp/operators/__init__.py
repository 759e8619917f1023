"""Simulated operators: code that produces hand frames or handle input like a person would."""
