"""Rerun recordings, plots and tables of predicted versus simulated results.

Empty until the scenarios/reports issue lands.
"""
