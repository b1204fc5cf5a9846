"""The paper's pipeline as a resumable job graph (``npst-robot reproduce``)."""
