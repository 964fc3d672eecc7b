"""Parts shared by every node: parameter declarations, recording, timing, the CLI."""
