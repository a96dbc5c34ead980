"""Hardware protocols: LX-224HV bus servos, MIT-protocol CAN actuators, serial IMUs."""
