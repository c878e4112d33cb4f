# guisectl: see tools/
