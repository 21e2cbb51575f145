"""The API's routers, one per domain (see ``service.app.ROUTERS``)."""
