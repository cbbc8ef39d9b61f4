"""Domain services: translate validated schemas into `planning` calls and back."""
