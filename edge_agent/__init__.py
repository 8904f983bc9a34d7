"""The truck side: friction estimation, applicator control, recording and upload."""
