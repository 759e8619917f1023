"""Meshes without physics: geometry-only hand–object contacts (python-fcl) and grasp candidates.

See ``docs/tuning.md``.
"""
from .candidates import (CandidateConfig, CandidateGenerator, ClosingSynergy, GraspCandidate,
                         candidates_from_recording, load_candidates, save_candidates, synergy_for)
from .fcl_contacts import (CONTACT_TOLERANCE_M, HandMeshContacts, LinkContact, finger_contacts_from_dict,
                           finger_contacts_to_dict)

__all__ = ["CONTACT_TOLERANCE_M", "CandidateConfig", "CandidateGenerator", "ClosingSynergy", "GraspCandidate",
           "HandMeshContacts", "LinkContact", "candidates_from_recording", "finger_contacts_from_dict",
           "finger_contacts_to_dict", "load_candidates", "save_candidates", "synergy_for"]
