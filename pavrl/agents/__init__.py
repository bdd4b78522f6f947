"""The learners: the Pavlovian agent, its n-step window, cue learning, planning and arbitration."""
