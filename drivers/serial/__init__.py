"""USB-serial IMUs over pyserial: our dev-board bridge (``bridge``), WitMotion WT901-family
(``witmotion``) and "CSV lines" sketches (``csv``). ``serial:PORT?baud=N&protocol=...``; the
decoders (``witmotion``, ``csvlines``) are pure, ``source`` owns the port."""
