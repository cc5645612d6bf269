"""What every part shares: the errors users can fix, atomic writes, the machine's defaults
and the one command-line convention of the tools."""
