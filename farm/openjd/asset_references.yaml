# Deadline Cloud job attachments: the .blend and the S(wi)SS repository go up, the frames come back.
# Paths are filled in at submission (deadline bundle submit --parameter BlendFile=... or the GUI).
assetReferences:
  inputs:
    filenames: []
    directories: []
  outputs:
    directories: []
  referencedPaths: []
