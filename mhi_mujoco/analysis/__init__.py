"""Analysis of a trace after the run: the leaderboard, events, tour metrics, stability
boundaries and the exact sampled-data theory.
"""
