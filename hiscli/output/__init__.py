"""The output layer, below everything that computes: folders written whole or not at all (`folders`),
provenance (`provenance`), tables and number formats (`tables`), the figure style and writer (`style`)."""
