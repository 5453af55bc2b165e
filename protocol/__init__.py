"""What crosses a process boundary, and what every side must agree on to reproduce a run."""
