"""The trained policies shipped with hoic, one per bundled object (``OBJECT.safetensors`` +
``OBJECT.json``), and their model card (``MODEL_CARD.md``)."""
