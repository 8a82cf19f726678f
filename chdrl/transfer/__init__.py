from chdrl.transfer.hook import PolicyTransferHook, TransferEvent

__all__ = ["PolicyTransferHook", "TransferEvent"]
