"""``softprio reproduce``: every experiment of the paper, its figures, Table I and a report."""
