"""The pipelines over the whole kit: `reproduce` (the paper's Table I) and `study` (beyond the paper)."""
