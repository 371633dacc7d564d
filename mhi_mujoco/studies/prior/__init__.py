"""Table 2 as a prediction: every unknown drawn from its prior."""
