"""`learner experiment serve-aware`: fixed against contextual strikes on the WAM (issue 16)."""
