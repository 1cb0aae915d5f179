"""Closed-loop evaluation: roll a controller out in the twin from unseen start poses and report
the success rate, the steps of successful trials and the failure modes."""
