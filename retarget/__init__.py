"""retarget: robots learn upper-body gestures by watching people.

capture -> Motion -> key frames -> Labanotation Score -> robot key poses -> trajectory -> servos.
"""

__version__ = "0.1.0"
