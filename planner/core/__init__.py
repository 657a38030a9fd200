"""Foundation: exceptions, files, signals, the resource budget and import shims.

Imports nothing of the project; every other folder may import it."""
