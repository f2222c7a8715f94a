"""The only package that imports cadquery/OCP: B-rep struts, fusing, export, CQ-editor API."""

from OCP.Message import Message  # noqa: E402

# OCCT prints transfer statistics to stdout through its default messenger; keep stdout for cqcell.
_messenger = Message.DefaultMessenger_s()
for _printer in list(_messenger.Printers()):
    _messenger.RemovePrinter(_printer)
