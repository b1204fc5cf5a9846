"""The YARP backend (``yarp``): TEO's arm through a remote_controlboard."""
