"""LX-224HV serial bus servos (Hiwonder/LewanSoul LX protocol).

Layers (STYLE §1): ``wire`` (framing, checksum, stream parser) → ``protocol`` (command
table, encoding, units) → ``bus`` (the split-phase control-loop driver) and ``link`` /
``bringup`` (blocking access and EEPROM writes for the bring-up tools).
"""
