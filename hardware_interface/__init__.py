"""Link to the real 2SR robot: LU serial protocol and motion capture."""
