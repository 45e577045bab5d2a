"""Attribute access over the JSON documents skyreg writes (docs/solve.md, docs/register.md)."""


class Record:
    """A read-only view of a JSON object: ``r.attitude.ra_deg`` for ``r["attitude"]["ra_deg"]``.

    Nested objects become Records, lists of objects lists of Records. ``r.to_dict()`` (or
    ``dict(r)``) gives the document back; ``"key" in r`` and ``r.get(key)`` work as on a dict.

    Parameters
    ----------
    data : dict
        The JSON object (copied shallowly).

    Raises
    ------
    AttributeError
        On a missing field (the message lists the fields) and on any assignment.
    """

    __slots__ = ("_data",)

    def __init__(self, data):
        object.__setattr__(self, "_data", dict(data))

    @staticmethod
    def wrap(value):
        """A JSON value as results show it.

        Parameters
        ----------
        value : object
            A value of a JSON document (dict, list, str, number, bool or None).

        Returns
        -------
        object
            A Record for a dict, a list of wrapped values for a list, else `value` itself.
        """
        if isinstance(value, dict):
            return Record(value)
        if isinstance(value, list):
            return [Record.wrap(v) for v in value]
        return value

    def __getattr__(self, name):
        if name.startswith("_"):  # private and dunder names (__setstate__, _data before it is set)
            raise AttributeError(name)
        try:
            return Record.wrap(self._data[name])
        except KeyError:
            raise AttributeError(
                f"no field {name!r}; fields: {', '.join(sorted(self._data))}") from None

    def __reduce__(self):
        # pickle (Dask, multiprocessing): rebuilt from the document; without this, unpickling
        # looked __setstate__ up through __getattr__ before _data existed and recursed forever.
        return (type(self), (self._data,))

    def __setattr__(self, name, value):
        raise AttributeError("skyreg results are read-only")

    def __getitem__(self, key):
        return Record.wrap(self._data[key])

    def __contains__(self, key):
        return key in self._data

    def __iter__(self):
        return iter(self._data)

    def keys(self):
        """The document's keys.

        Returns
        -------
        dict_keys
            The top-level keys, in the document's order.
        """
        return self._data.keys()

    def get(self, key, default=None):
        """One field, or a default when it is absent.

        Parameters
        ----------
        key : str
            The field name.
        default : object, optional
            Returned when the field is absent (None unless given).

        Returns
        -------
        object
            The field (wrapped as attribute access gives it) or `default`.
        """
        return Record.wrap(self._data.get(key, default))

    def to_dict(self):
        """The JSON document behind the record.

        Returns
        -------
        dict
            The document itself (not a copy: do not modify it).
        """
        return self._data

    def __dir__(self):
        return list(self._data)

    def __repr__(self):
        keys = ", ".join(list(self._data)[:8])
        more = ", ..." if len(self._data) > 8 else ""
        return f"Record({keys}{more})"
