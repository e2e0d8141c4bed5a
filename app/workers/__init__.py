"""The pool of solver worker processes and the tasks they run."""
