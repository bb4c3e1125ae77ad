"""Posture-based retargeting (Baek et al. 2003, section 4): the reference dance on the
player's body, keeping its intra-body contacts."""

from clonemotion.retarget.contacts import Contact, detect_contacts
from clonemotion.retarget.posture import Retargeted, copy_onto, retarget

__all__ = ["Contact", "Retargeted", "copy_onto", "detect_contacts", "retarget"]
