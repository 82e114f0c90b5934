"""Sample bench files and the script that makes them (`make_samples.py`)."""
