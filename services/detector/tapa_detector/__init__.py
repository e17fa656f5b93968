"""TaPA detector service: one interface ``detect(frame, vocabulary) -> [label, score, box]``, many backends."""
